"""The numbers that paper_repro.md quotes about the task are the ones in the committed results."""

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_paper_repro_quotes_the_committed_env_report():
    report = json.loads((ROOT / "results/reference/env_report.json").read_text())
    doc = (ROOT / "paper_repro.md").read_text()
    r_min, r_max = report["reachable_radius_m"]
    scripted = report["scripted_ik"]
    kin = scripted["kinematic"]
    expected = [
        f"| {r_min:.3f} m to {r_max:.3f} m |",
        f"| {100 * report['literal_box_unreachable_fraction']:.1f}% |",
        f"{kin['episodes']} seeded reachable targets: success | {100 * kin['success_rate']:.1f}% |",
        f"| {kin['steps_to_success_median']:.0f} / {kin['steps_to_success_p99']:.0f} / {kin['steps_to_success_max']} |",
        f"at most {kin['steps_to_success_max']} steps",
        f"{scripted['dynamic']['episodes']} targets: success | {100 * scripted['dynamic']['success_rate']:.1f}% |",
        f"{scripted['kinematic_literal_box']['episodes']} targets: success | {100 * scripted['kinematic_literal_box']['success_rate']:.1f}% |",
        f"reaches {100 * scripted['kinematic_literal_box']['success_rate']:.1f}% there",
    ]
    missing = [text for text in expected if text not in doc]
    assert not missing, f"paper_repro.md does not match results/reference/env_report.json: {missing}"
    assert report["config"]["max_episode_steps"] == 100 and "episode length 100" in doc
