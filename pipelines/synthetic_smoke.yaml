# Every stage on a synthetic session made on the spot (a smoke test of an installation).
#   tacdata pipeline run pipelines/synthetic_smoke.yaml --set out=/tmp/smoke
name: synthetic-smoke
description: Record a small synthetic session, ingest, check, analyse and view it.
vars:
  out: smoke
steps:
  - synth: ["${out}/raw", --task, plug, --task, fruit, --episodes, "1", --rgb-size, 96x128, --tactile-size, 120x160]
  - ingest: ["${out}/raw", --out, "${out}/dataset", --view-features, --tactile-video, copy]
  - check: ["${out}/dataset"]
  - phases: ["${out}/raw", --out, "${out}/q2", --no-figures]
  - view: ["${out}/raw", --episode, "0", --save, "${out}/episode0.rrd"]
