# A folder of per-episode MCAP files (Foxglove protobuf or ROS 2 CDR) -> dataset + Q2 analysis.
#   tacdata pipeline run pipelines/mcap_ingest.yaml --set raw=/data/mcap --set out=/data/out
name: mcap-ingest
description: Ingest MCAP episodes with the Flexiv MCAP schema, check the dataset and run the Q2 diagnostic.
vars:
  raw: raw-mcap
  out: out
  schema: schemas/flexiv_intac_mcap.yaml
steps:
  - ingest: ["${raw}", --schema, "${schema}", --out, "${out}/dataset", --view-features, --tactile-video, copy]
  - check: ["${out}/dataset"]
  - phases: ["${raw}", --schema, "${schema}", --out, "${out}/q2"]
