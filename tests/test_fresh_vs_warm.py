"""Results do not depend on what ran before in the process.

The kept caches (controller polynomials, the box's shifted polynomials, the simulator's kept
steps, the worker pool) are for speed only: the paper's certificates and the tuned design's,
computed in a fresh interpreter and after a warm session that certified other boxes and
simulated first, must be identical (every field but the wall time).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from quietloop._lib._strict_json import strict_json
from quietloop._scenario._scenario_file import load_scenario
from quietloop.analysis import robust_stability_margin

ROOT = Path(__file__).resolve().parents[1]
FILES = ["table1_proposed_r2.toml", "table1_proposed_r5.toml", "tune_paper_tuned.toml"]

SCRIPT = """
import json, sys
from pathlib import Path
from quietloop._scenario._scenario_file import load_scenario
from quietloop._lib._strict_json import strict_json
from quietloop.analysis import robust_stability_margin
out = {}
for name in sys.argv[1:]:
    scn = load_scenario(Path("src/quietloop/scenarios") / name)
    d = robust_stability_margin(scn.box, scn.law).to_dict()
    d.pop("seconds")
    out[name] = strict_json(d)
print(json.dumps(out, sort_keys=True))
"""


def _warm_up() -> None:
    """Other work first, in another order: other boxes' certificates, then a simulation."""
    for name in ("table1_hgo.toml", "fig1.toml", *reversed(FILES)):
        scn = load_scenario(ROOT / "src/quietloop/scenarios" / name)
        robust_stability_margin(scn.box, scn.law, decay_rate=False)
    scn = load_scenario(ROOT / "src/quietloop/scenarios/fig1.toml")
    scn.simulate()


def test_certificates_are_the_same_fresh_and_warm():
    fresh = json.loads(subprocess.run([sys.executable, "-c", SCRIPT, *FILES], cwd=ROOT,
                                      capture_output=True, text=True, check=True).stdout)
    _warm_up()
    for name in FILES:
        scn = load_scenario(ROOT / "src/quietloop/scenarios" / name)
        warm = robust_stability_margin(scn.box, scn.law).to_dict()
        warm.pop("seconds")
        assert json.loads(json.dumps(strict_json(warm), sort_keys=True)) == fresh[name], name
