"""Run records: what made a result (config, seed, code version, machine), written atomically."""

import json
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from mptjax import __version__, config
from mptjax.io.atomic import write_text

PACKAGES = ("jax", "jaxlib", "flax", "optax", "numpy", "scipy", "opencv-python-headless", "pyyaml")


def _git_commit():
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "mptjax"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def environment():
    """Versions and machine, for the run record."""
    import jax

    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "mptjax": __version__, "git_commit": _git_commit(), "python": sys.version.split()[0],
        "packages": versions, "platform": platform.platform(), "machine": platform.machine(),
        "processor": platform.processor() or None,
        "devices": [str(d) for d in jax.devices()],
    }


def write_json(path, data):
    write_text(path, json.dumps(data, indent=2, sort_keys=False, default=float) + "\n")


def write_run_record(out_dir, cfg, command, **extra):
    """Write ``config.yaml`` (the resolved config) and ``run.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    write_text(out_dir / "config.yaml", config.dump(cfg))
    write_json(out_dir / "run.json", {"command": command, "seed": cfg.seed,
                                      "config": config.to_dict(cfg), "environment": environment(),
                                      **extra})
