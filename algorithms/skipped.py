"""Why a log's line went into no row: the reasons its skipped lines are listed with."""

PREAMBLE = "header or preamble"
NOT_A_ROW = "not a row of numbers"
