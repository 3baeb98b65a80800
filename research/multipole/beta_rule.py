"""The terms-per-series rule against beta: three disks of R = 0.05 in the sheared channel (a pair
at GAP and a squirmer at GAP from the bottom wall), each tolerance against the same solve at p + 10
(GMRES 1e-13); errors of v and R omega over alpha/2.  ``python research/multipole/beta_rule.py``."""
import numpy as np
from squirm.geometry import Box, Particles
from squirm.multipole.method import MultipoleMethod
R=0.05; box=Box(1.0,1.0,(True,False),(-0.5,0.5))
for gap in [0.27, 0.08]:
  x = np.array([[0.5,0.5],[0.5+ (2+gap)*R*np.cos(0.6), 0.5+(2+gap)*R*np.sin(0.6)],[0.3, R*(1+gap)]])
  for beta in [0, 3, 10, -10]:
    P = Particles(x, [0.3, 2.0, 0.0], 1.0, R, beta=beta)
    for tol in [1e-2, 1e-4, 1e-6]:
        m = MultipoleMethod(box, tol=tol); s = m.solve(P)
        r = MultipoleMethod(box, tol=tol, p=s.p+10); r.gmres_tol=1e-13; sr = r.solve(P)
        dv = np.abs(s.v-sr.v).max()/0.5; dw = (R*np.abs(s.omega-sr.omega)).max()/0.5
        print(f"gap {gap} beta {beta:4} tol {tol:g} p {s.p} dv/(a/2) {dv:.2e} R dw/(a/2) {dw:.2e}  {'FAIL' if max(dv,dw)>tol else ''}")
