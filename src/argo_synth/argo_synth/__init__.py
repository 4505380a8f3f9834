"""argo-synth: semi-synthetic AV1-layout LiDAR logs with ground truth, rendered from real Argoverse scenes or a procedural town."""
