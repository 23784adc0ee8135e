"""For the clinic: the next-session recommendation of a recorded session, with its interval,
warnings and audit trail (the library behind the `elsa-hitl` command).

* `session`: a recorded session's block, features against the references (`SessionBlock`);
* `ensemble`: the deployed model's bootstrap `Ensemble` and its training data's `Coverage`
  (fitted once by the `clinic` stage);
* `advice`: `advise`, the recommendation with its interval, predicted gait change and warnings;
* `audit`: the JSON-lines audit trail of every recommendation.

The card (one HTML page per session) is presentation and lives in `elsa_hitl.figures.clinic`.
"""

from elsa_hitl.clinic.advice import Advice, AdviceSettings, advise, landing_markdown
from elsa_hitl.clinic.audit import append_record, audit_record, session_hash
from elsa_hitl.clinic.ensemble import Coverage, Ensemble, fit_ensemble, model_hash
from elsa_hitl.clinic.session import SessionBlock, session_block

__all__ = [
    "Advice",
    "AdviceSettings",
    "Coverage",
    "Ensemble",
    "SessionBlock",
    "advise",
    "append_record",
    "audit_record",
    "fit_ensemble",
    "landing_markdown",
    "model_hash",
    "session_block",
    "session_hash",
]
