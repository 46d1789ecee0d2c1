from sylva.cli import main

raise SystemExit(main())
