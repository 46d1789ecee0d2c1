"""``sylva eval stand-detection``: ``sylva detect --mode stand`` (run as a user runs it) on
sylva::sim stands, the independent stand model sylva.standgen and the labelled real plots
(as published, on a 30 % slope, with heights above the ground): recall, precision and DBH
RMSE against the truth stems at 1.3 m, 0.5 m match radius, one detection per stem; doubtful
stems (and the stand model's saplings) count neither way. See sylva.evaluation.scoring."""


def register(subparsers):
    """Adds ``sylva eval stand-detection`` to the evaluation sub-verbs (`subparsers`): every
    pool but the airborne one, detection only."""
    from . import three_sources

    p = subparsers.add_parser("stand-detection",
                              help="sylva detect --mode stand on sylva::sim, sylva.standgen and real plots")
    three_sources.add_arguments(p)
    p.set_defaults(func=lambda args: three_sources.run_from_args(
        args, ("detection",), [k for k in three_sources.TARGETS if k != "als"]))
