"""Softening preset (N = 41): the lattice branch from Theta = 0.328 down, where order 2 has Hopf points
(0.326955, 0.326914): Neimark-Sacker points of the lattice's periodic orbits."""
import time

import duffing_lattice as dl
from duffing_lattice.solvers.continuation import continuation
from duffing_lattice.solvers.lattice_continuation import lattice_branch

c = dl.preset("paper-softening")
br = continuation(c, "Theta", 0.328, 0.3265, ds=1e-2, save_states=True)
print("order2", [(s.kind, round(s.param, 9)) for s in br.special_points])
br1 = continuation(c, "Theta", 0.328, 0.3265, ds=1e-2, model="order1", A0=br.states[0])
print("order1", br1.status, [(s.kind, round(s.param, 9)) for s in br1.special_points])
t = time.time()
lb = lattice_branch(c, 0.328, 0.3265, A0=br.states[0], ds=1e-2, ds_max=0.1)
print("lattice", time.time() - t, lb.status, lb.message, len(lb))
for s in lb.special_points:
    print(s)
print(lb.n_unstable)
