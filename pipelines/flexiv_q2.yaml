# Flexiv + InTac session tree -> checked LeRobot dataset + the paper's Q2 analysis (lag 1 and 5).
#   tacdata pipeline run pipelines/flexiv_q2.yaml --set raw=/data/flexiv --set out=/data/out
name: flexiv-q2
description: Ingest a Flexiv session tree (tactile views copied), check it, and reproduce the Q2 diagnostic at lag 1 and 5.
vars:
  raw: raw
  out: out
  schema: flexiv_intac
steps:
  - ingest: ["${raw}", --schema, "${schema}", --out, "${out}/dataset", --view-features, --tactile-video, copy, --keep-going]
  - check: ["${out}/dataset"]
  - phases: ["${raw}", --schema, "${schema}", --out, "${out}/q2", --per-task, "60"]
  - phases: ["${raw}", --schema, "${schema}", --out, "${out}/q2_lag5", --per-task, "60", --lag, "5"]
