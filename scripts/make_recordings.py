"""Generate the recordings shipped in hillmj/data/recordings (seeded, reproducible).

All are synthetic: the reference model with the thesis' fitted Model 5b (Hatze, Table 4.2
Λ_D,H*) generates them with known stimulation, 500 Hz sampling and Gaussian noise
(0.05 N / 5 µm). Three families (MODEL.md §5):

* ``iso_clean_<l>``: the ten thesis lengths, σ = 1 on [0.1, 1.1) s, noise only.
* ``iso_artefact_<l>``: the same with the thesis' real-data artefacts: switch-off times
  1.054 s (0.85), 1.08 s (0.88-0.94), 1.108 s (1.03-1.08), else 1.1 s; an active-force decline of
  3 %/s from 0.5 s; passive offsets of -2 N at 1.03 and +2 N at 1.06 l_ref.
* ``iso_<pattern>_<l>``: non-rectangular stimulation (ramp, sub-maximal plateau, doublet).
* ``conc_100g``: a 100 g lift from 0.97 l_ref, σ = 1 from 0.034 s (Ch 9), MTC length recorded.

Each CSV has a JSON sidecar with metadata (mode, length/mass, preset, activation) and the
truth (stimulation, parameters, noise, artefacts) used only for scoring. ``index.json``
lists the sets; ``default`` is what ``make demo`` reconstructs.

    python scripts/make_recordings.py [--out hillmj/data/recordings] [--force]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import hillmj
from hillmj.io import OutputDir
from hillmj.protocols import ISOMETRIC_LENGTHS
from hillmj.recordings import write_recording
from hillmj.targets import Artefacts, random_stimulation, synthesize

SEED = 20150101
VARIANT = "model5b"
SWITCH_OFF = {0.85: 1.054, 0.88: 1.08, 0.91: 1.08, 0.94: 1.08, 1.03: 1.108, 1.06: 1.108, 1.08: 1.108}
OFFSETS = {1.03: -2.0, 1.06: 2.0}
PATTERN_CASES = (("ramp", 1.00), ("plateau", 0.94), ("doublet", 1.03))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="hillmj/data/recordings")
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    out = OutputDir(args.out, force=args.force)
    with out:
        muscle = hillmj.load_muscle("piglet_soleus", activation=VARIANT)
        rng = np.random.default_rng(SEED)
        sets: dict[str, list[str]] = {"clean": [], "artefact": [], "pattern": [], "concentric": []}
        for rel in ISOMETRIC_LENGTHS:
            name = f"iso_clean_{rel:.2f}"
            proto = hillmj.Isometric(l_mtc_rel=rel)
            write_recording(out, name, synthesize(muscle, proto, rng, meta={"family": "clean"}))
            sets["clean"].append(name)
        for rel in ISOMETRIC_LENGTHS:
            name = f"iso_artefact_{rel:.2f}"
            proto = hillmj.Isometric(l_mtc_rel=rel, stimulation=hillmj.Stimulation.pulse(0.1, SWITCH_OFF.get(rel, 1.1)))
            art = Artefacts(decline_per_s=0.03, decline_start=0.5, passive_offset=OFFSETS.get(rel, 0.0))
            write_recording(out, name, synthesize(muscle, proto, rng, artefacts=art, meta={"family": "artefact"}))
            sets["artefact"].append(name)
        for pattern, rel in PATTERN_CASES:
            name = f"iso_{pattern}_{rel:.2f}"
            stim, desc = random_stimulation(rng, (0.0, 1.6), pattern=pattern)
            rec = synthesize(
                muscle,
                hillmj.Isometric(l_mtc_rel=rel, stimulation=stim),
                rng,
                meta={"family": "pattern", "pattern": desc},
            )
            write_recording(out, name, rec)
            sets["pattern"].append(name)
        conc = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
        write_recording(out, "conc_100g", synthesize(muscle, conc, rng, meta={"family": "concentric"}))
        sets["concentric"].append("conc_100g")
        index = {
            "generator": "scripts/make_recordings.py",
            "seed": SEED,
            "muscle": {"preset": "piglet_soleus", "activation": VARIANT},
            "sets": sets,
            "default": ["iso_clean_0.94", "iso_clean_1.00", "iso_artefact_1.00", "iso_plateau_0.94", "conc_100g"],
        }
        out.write_text("index.json", json.dumps(index, indent=2) + "\n")
    print(f"wrote {sum(len(v) for v in sets.values())} recordings to {out.root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
