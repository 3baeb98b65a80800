"""As it ran at 0d19609 (from /tmp; kept for the record of fallbacks_10000_*_0d19609.jsonl): 20 steps of
benchmarks/contacts.py's swimmers at N disks, 60 %, through Contacts, where the OSQP fallback is replaced by the
Newton method with max_outer 500 (OSQP takes more than 15 minutes at 10,000 disks); "fallbacks" counts the steps
that passed the 50 outer iterations, "f" is the factorisations of the last solve of the step.
Usage: python research/contacts/fallbacks_0d19609.py 20 lattice | compression 10000"""
import sys, time, json, pickle, numpy as np
sys.path.insert(0, '/work/main/benchmarks'); sys.path.insert(0, '/work/main')
from contacts import H_OVER_R
import squirm.contact as C
from squirm.contact import Contacts
from squirm.geometry import Box, Particles
from squirm.placement import compressed_placement, lattice_placement
steps = int(sys.argv[1]); placement = sys.argv[2]; n = int(sys.argv[3])
failed = []
def fallback(Vs, gaps, warm=None, **kw):
    failed.append((Vs, gaps)); pickle.dump(failed, open('/tmp/s3/failed_%s_%d.pkl' % (placement, n), 'wb'))
    V, lam, f = C.project_newton(Vs, gaps, max_outer=500)
    print('fallback: newton with max_outer 500 ->', V is not None, f, flush=True)
    return V, lam, f
C.project_osqp = fallback
R = np.sqrt(0.6 / (np.pi * n)); h = H_OVER_R * R; dt = 0.02 * R / 0.0195
box = Box(); rng0 = np.random.default_rng(0)
x = lattice_placement(box, n, R, h, rng0, sweeps=3) if placement == 'lattice' else compressed_placement(box, n, R, h, rng0)[0]
rng = np.random.default_rng(1); theta = rng.uniform(0, 2 * np.pi, n)
proj = Contacts(h=h); qps = []
for s in range(steps):
    v = 0.5 * np.stack([np.cos(theta), np.sin(theta)], 1)
    qps.append((x.copy(), v.copy()))
    c0 = time.process_time(); V = proj(box, Particles(x, theta, 1.0, R), v, dt); t = time.process_time() - c0
    print(json.dumps({"n": n, "step": s, "f": proj.iterations, "ms": round(t * 1e3, 1), "fallbacks": proj.fallbacks, "active": proj.active}), flush=True)
    x, _ = box.wrap(x + dt * V); theta = theta + np.sqrt(2 * dt) * rng.standard_normal(n)
pickle.dump({"qps": qps, "R": R, "h": h, "dt": dt}, open('/tmp/s3/seq_%s_%d.pkl' % (placement, n), 'wb'))
