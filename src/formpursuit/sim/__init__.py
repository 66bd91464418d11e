"""The batched simulator: ``B`` episodes of ``n`` defenders and one attacker stepped at once with numpy,
and the outcome rules that judge them.  Depends on ``policies``, ``world`` and ``settings``."""
