"""Policy evaluation: rollouts in any simulator backend and their metrics."""
