"""The paper's semi-analytic model: the surface constraint approach (Eqs 2-22).

``spec`` (the problem, validated), ``surfaces`` and ``expr`` (r(theta), G(theta); Eqs 3, 13-17),
``model`` (Eqs 2-12, 20 in CasADi), ``quadrature``, ``transcription`` (the multi-stage NLP,
Eq 22), ``solve`` (evaluate, IPOPT multi-start, dense trajectory), ``results``, and
``baseline`` (the paper's own SciPy method).
"""
