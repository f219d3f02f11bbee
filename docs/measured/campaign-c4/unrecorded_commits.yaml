# Commits that results under docs/measured name but whose code is not in the repository
# (commit -> why, one line). The report (taec.report.provenance) shows their runs as
# "code not recorded"; tests/test_provenance.py accepts a commit listed here in place of
# one in HEAD's history.
e50e067: "runner commit of branch c4-runner3 (358291a + the next_time_of_day fix in campaign.py, README 2026-12-23), not in the repository; a rebuild as 358291a + 5884c50's fix matched no sha (its message is unknown)"
