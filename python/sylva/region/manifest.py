"""The manifest of a regional job in its output folder: manifest.json holds the job's
parameters (and how they were chosen), tiles.jsonl one line per finished tile, appended as
each finishes, so that a rerun of the same job skips them (resumability). Appending keeps
the cost per tile constant for jobs of many thousand tiles."""
import hashlib
import json
import os

MANIFEST_NAME = "manifest.json"
TILES_NAME = "tiles.jsonl"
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


def read_tiles(out_dir):
    """{tile key: entry} of tiles.jsonl; a line cut short by a kill is ignored (its tile is
    redone)."""
    tiles = {}
    path = os.path.join(out_dir, TILES_NAME)
    if not os.path.exists(path):
        return tiles
    with open(path) as f:
        for line in f:
            try:
                entry = json.loads(line)
            except ValueError:
                continue
            if isinstance(entry, dict) and "tile" in entry:
                tiles[entry["tile"]] = entry
    return tiles


def previous_job(out_dir):
    """The job recorded in out_dir's manifest.json (dict), or None when there is none or it
    is unreadable (Manifest() then says why)."""
    try:
        with open(os.path.join(out_dir, MANIFEST_NAME)) as f:
            old = json.load(f)
    except (OSError, ValueError):
        return None
    return old.get("job") if isinstance(old, dict) and old.get("format") == FORMAT else None


class Manifest:
    """Loaded from or created in `out_dir`. `save()` writes manifest.json; `record()` appends
    a finished tile to tiles.jsonl."""

    def __init__(self, out_dir, job):
        self.out_dir = out_dir
        self.path = os.path.join(out_dir, MANIFEST_NAME)
        self.tiles_path = os.path.join(out_dir, TILES_NAME)
        self.job = job
        self.key = job_key(job)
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
                                 "{} and {} to start afresh".format(self.path, ", ".join(diff[:6]), MANIFEST_NAME,
                                                                    TILES_NAME))
            self.tiles = read_tiles(out_dir)
        else:
            self.tiles = {}
            if os.path.exists(self.tiles_path):
                os.remove(self.tiles_path)  # tiles of a job whose manifest is gone

    def done(self, key, out_dir=None):
        """True when the tile is recorded and its files are still there."""
        entry = self.tiles.get(key)
        if entry is None:
            return False
        return all(os.path.exists(os.path.join(out_dir or self.out_dir, p)) for p in entry.get("files", []))

    def record(self, key, entry):
        """Records the finished tile `key` with its `entry` (the tile task's figures and
        ``files``, relative to the output folder): appends it to tiles.jsonl and syncs it
        to disk, so that a kill right after loses no finished tile."""
        entry = dict(entry, tile=key)
        self.tiles[key] = entry
        with open(self.tiles_path, "a") as f:
            f.write(json.dumps(entry, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def save(self, extra=None):
        """Writes manifest.json atomically; `extra` entries (how the parameters were chosen)
        are kept."""
        self.extra.update(extra or {})
        data = dict(self.extra)
        data.update({"format": FORMAT, "version": VERSION, "key": self.key, "job": self.job,
                     "tiles_file": TILES_NAME})
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
            f.write("\n")
        os.replace(tmp, self.path)
