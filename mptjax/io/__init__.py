"""Files at the edge: MOTChallenge text formats, sequence info, atomic writes."""
