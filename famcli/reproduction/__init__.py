"""The pieces of ``make reproduce`` that are more than a famcli command: studies, verdicts, generated notes.

- :mod:`famcli.reproduction.homing_study`: the thesis's closed-loop homing (§VII) as the thesis flew it,
  replicated with heading noise, and the ablations that find the cause of each difference.
- :mod:`famcli.reproduction.conclusions`: every qualitative claim of thesis §§V–VIII as a row with
  famcli's evidence and a verdict decided by confidence intervals.
- :mod:`famcli.reproduction.notes`: setup notes written from what a step's ``run.json`` records.
- :mod:`famcli.reproduction.hsv_ablation`: the sports hall's HSV, one change at a time.
- :mod:`famcli.reproduction.report`, :mod:`~famcli.reproduction.html`, :mod:`~famcli.reproduction.checks`:
  REPORT.md's text, REPORT.html, and the checks a finished run passes.

:mod:`famcli.reproduce` holds the plan and runs the steps.
"""

from famcli.reproduction.conclusions import Claim, Verdict, evaluate_claims, tally
from famcli.reproduction.homing_study import HomingSetup, study_setups

__all__ = ["Claim", "Verdict", "evaluate_claims", "tally", "HomingSetup", "study_setups"]
