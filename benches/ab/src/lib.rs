//! Empty: the A/B harness is the bench `paired`.
