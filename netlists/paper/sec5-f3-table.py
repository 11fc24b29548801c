"""Writes the pwl table of the attacker F3 in sec5-f3.cir.

F_e, the equivalent edge function between v1 and v4 of the section V network
without e14, is the inverse of the series relation of the path e1-e3:
zeta(mu) = sum_k (mu/w_k)^(1/alpha_k), (w, alpha) = (3, 0.4), (2, 0.5), (4, 0.2).
The table holds exact points (z, -F_e(z)) (F_e by bisection) on [-9, 9], spaced
from z = 9 down so that the chord stays within TOL of F_e (F_e is concave on
z > 0), plus (+-10, -+F_e(9)) so that F3 = -F_e(9) sgn z beyond |z| = 9.

Usage: python3 sec5-f3-table.py TOL OUT     (sec5-f3.cir: TOL = 4e-6)
OUT gets the '+ (z,i) ...' continuation lines of the `.model f3 pwl` card.
"""
import math
E=[(3,0.4),(2,0.5),(4,0.2)]
def zeta(mu): return sum((mu/w)**(1/a) for w,a in E)
def fe(z):
    if z==0: return 0.0
    s=1 if z>0 else -1; z=abs(z)
    lo,hi=0.0,1.0
    while zeta(hi)<z: hi*=2
    for _ in range(200):
        m=0.5*(lo+hi)
        if m==lo or m==hi: break
        if zeta(m)<z: lo=m
        else: hi=m
    return s*0.5*(lo+hi)
def gap(a,b):
    # max of fe - chord on [a,b], sampled
    fa,fb=fe(a),fe(b); g=0
    for k in range(1,16):
        x=a+(b-a)*k/16; c=fa+(fb-fa)*(x-a)/(b-a); g=max(g,fe(x)-c)
    return g
import sys
tgt=float(sys.argv[1]); Z=9.0
nodes=[Z]; z=Z
while z>0:
    h=min(z,0.5)
    while h>1e-300:
        a=max(z-h,0.0)
        if gap(a,z)<=tgt: break
        h*=0.7
    z=max(z-h,0.0)
    if z<1e-14: z=0.0
    nodes.append(z)
nodes=sorted(set(nodes))
print(len(nodes), nodes[:5], fe(9.0), fe(100.0), file=sys.stderr)
pos=[(x,-fe(x)) for x in nodes if x>0]
pts=[(-x,-y) for x,y in reversed(pos)]+[(0.0,0.0)]+pos
# beyond ±9: constant -F_e(9)
f9=fe(9.0)
pts=[(-10.0,f9)]+pts+[(10.0,-f9)]
out=open(sys.argv[2],'w')
line=[]
for x,y in pts:
    line.append("(%r,%r)"%(x,y))
    if len(line)==4:
        out.write("+ "+" ".join(line)+"\n"); line=[]
if line: out.write("+ "+" ".join(line)+"\n")
