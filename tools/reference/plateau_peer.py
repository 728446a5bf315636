"""The plateau selection's independent peer: every cell of a threshold grid read as the mean
accuracy of the cells within a number of grid steps of it (`scipy.ndimage.generic_filter`, the
neighbourhood cut at the grid's edge), then the paper's selection within a budget on those means.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/plateau_peer.py

It reads the scikit-learn peer's own grid (`fixtures/front-log-posteriors.json`, written by
`generate_front.sh`) and writes `fixtures/plateau.json`: for each case (steps, confidence,
budget), the pair chosen, its own accuracy and the mean it was chosen on.
`evaluation/tests/peer.rs` selects on the same cells and compares.
"""

import json
import pathlib
import sys

import numpy as np
from scipy import ndimage

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from front_peer import front, select  # noqa: E402

FIXTURES = pathlib.Path(__file__).parent / "fixtures"
CASES = [
    (1, 0.95, None),
    (1, 0.9, 0.4),
    (1, 0.99, None),
    (1, 0.97, 0.4),
    (2, 0.95, None),
    (2, 0.9, 0.25),
    (3, 0.97, 0.45),
]


def plateau(cells, steps):
    """The cells with `accuracy` the neighbourhood's mean and `own_accuracy` their own."""
    ratios = sorted({c["ratio_threshold"] for c in cells})
    sums = sorted({c["sum_threshold"] for c in cells})

    def at(c):
        return ratios.index(c["ratio_threshold"]), sums.index(c["sum_threshold"])

    grid = np.full((len(ratios), len(sums)), np.nan)
    for c in cells:
        grid[at(c)] = c["accuracy"]
    size = 2 * steps + 1
    mean = ndimage.generic_filter(grid, np.nanmean, size=size, mode="constant", cval=np.nan)
    return [dict(c, own_accuracy=c["accuracy"], accuracy=float(mean[at(c)])) for c in cells]


def main():
    peer = json.loads((FIXTURES / "front-log-posteriors.json").read_text())
    out = []
    for steps, confidence, budget_s in CASES:
        chosen = select(front(plateau(peer["cells"], steps)), confidence, budget_s)
        out.append(
            {
                "steps": steps,
                "confidence": confidence,
                "max_decision_s": budget_s,
                "ratio_threshold": chosen["ratio_threshold"],
                "sum_threshold": chosen["sum_threshold"],
                "accuracy": chosen["own_accuracy"],
                "plateau_accuracy": chosen["accuracy"],
                "choice": chosen["choice"],
            }
        )
    report = {"grid": "front-log-posteriors.json", "selections": out}
    (FIXTURES / "plateau.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
