"""depaint.train: training from Python over the C++ library trainer.

=== PLACE RESERVED FOR depaint.train (issue 12, second half) ===
The contract is src/run/trainer.hpp (run::train). The binding is written
(python/train_binding.cpp) and is compiled into depaint._core only when the
CMake target depaint_run exists; until then train() raises NotImplementedError.
"""
from . import _config, _core


def train(config=None, out=None, callback=None, **overrides):
    """Train a team as ``depaint train --config CONFIG --out OUT --set k=v ...`` does.

    ``config``: a TOML file (None: defaults); ``out``: the run folder
    (None: runs/train); ``callback(row)``: called after every iteration with
    that iteration's metrics.csv row as a dict, return False to stop (the run
    keeps everything reported, as after Ctrl-C); ``overrides``: config keys as
    keyword arguments (as for the environments). Returns a dict with
    ``status``, ``iterations_done``, the paths written and ``summary_json``.
    """
    if not getattr(_core, "HAVE_TRAINER", False):
        raise NotImplementedError("depaint.train needs the C++ library trainer (src/run, target depaint_run), "
                                  "which this build does not have yet")
    toml = _config.resolve(config, **overrides)  # bad keys and values fail here, naming the key
    return _core.train(toml, "runs/train" if out is None else str(out), callback)
