"""Solvers, lowest first: the scipy reference stepper (``reference``), the compiled batched
DOP853 (``batched``), the steady-state criterion (``steady``), the two backends behind one request
(``backends``), the time-domain API (``run``: ``simulate``, ``steady_state``, ``steady_states``,
``ensemble``) and its results (``time_results``), Newton (``newton``), shooting (``shooting``)
and continuation (``continuation``). The public names are re-exported by ``duffing_lattice``.
"""
