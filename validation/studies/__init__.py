"""Many runs and verdicts: validate, margins, Monte Carlo, regression check, certify."""
