"""The manifest of a regional job in its output folder: the job's parameters and the tiles
finished so far, so that a rerun of the same job skips them (resumability)."""
import hashlib
import json
import os

MANIFEST_NAME = "manifest.json"
FORMAT = "sylva-region-manifest"
VERSION = 1


def job_key(job):
    """Digest of the job parameters that decide the result (inputs, grid, configuration)."""
    text = json.dumps(job, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _differences(a, b, prefix=""):
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, prefix + k + ".")
        elif va != vb:
            out.append(prefix + k)
    return out


class Manifest:
    """Loaded from or created in `out_dir`; `record()` writes it atomically after each tile."""

    def __init__(self, out_dir, job):
        self.path = os.path.join(out_dir, MANIFEST_NAME)
        self.job = job
        self.key = job_key(job)
        self.tiles = {}
        self.extra = {}
        if os.path.exists(self.path):
            try:
                with open(self.path) as f:
                    old = json.load(f)
            except (OSError, ValueError) as exc:
                raise OSError("{}: unreadable manifest ({}); remove it to start the job afresh".format(
                    self.path, exc))
            if old.get("format") != FORMAT:
                raise ValueError("{}: not a sylva region manifest".format(self.path))
            if old.get("key") != self.key:
                diff = _differences(old.get("job", {}), job) or ["(parameters)"]
                raise ValueError("{} holds another job (it differs in {}); use another output folder or remove "
                                 "the manifest to start afresh".format(self.path, ", ".join(diff[:6])))
            self.tiles = old.get("tiles", {})

    def done(self, key, out_dir):
        """True when the tile is recorded and its files are still there."""
        entry = self.tiles.get(key)
        if entry is None:
            return False
        return all(os.path.exists(os.path.join(out_dir, p)) for p in entry.get("files", []))

    def record(self, key, entry):
        self.tiles[key] = entry
        self.save()

    def save(self, extra=None):
        """Writes the manifest; `extra` entries (how the parameters were chosen) are kept."""
        self.extra.update(extra or {})
        data = dict(self.extra)
        data.update({"format": FORMAT, "version": VERSION, "key": self.key, "job": self.job, "tiles": self.tiles})
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
            f.write("\n")
        os.replace(tmp, self.path)
