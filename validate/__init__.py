"""twinplan's validation: MuJoCo replay, disturbances, metrics, recording, and the CLI."""
