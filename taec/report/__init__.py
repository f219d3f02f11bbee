"""The ``aggregate`` stage's library: runs -> the paper's tables, figures and claims.

``runs`` finds and loads every expected run (naming missing and partial ones), ``tables``
computes budgets, finals and thresholds, ``claims`` checks the paper's headline numbers,
``figures`` draws Fig. 7 and Fig. 10, ``markdown`` renders tables, ``build`` writes
``data/report/``, and ``offline`` makes `dvc plots` HTML that needs no internet.
"""

from taec.report.build import build_report

__all__ = ["build_report"]
