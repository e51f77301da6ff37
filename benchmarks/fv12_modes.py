"""FV12 mode shapes against the Kirchhoff plate's: is the FEM's mode order the thin-plate order?

The converged Legendre Ritz of the free Kirchhoff plate (as femgran.fem.analytic.free_plate_kirchhoff_frequencies,
16 x 16 terms, with its eigenvectors) evaluated at the solid's top-face nodes, against the FEM's u_z there:
MAC = (u.w)^2 / (u.u w.w) between FEM modes 7-14 and Kirchhoff modes 4-11 (a pair's two members share
their MAC between them: the mesh picks its own basis of the pair).

    python benchmarks/fv12_modes.py [h]     (h in m, one layer of P2 tets; default 0.5)
"""
import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np, scipy.linalg as sl, tempfile, pathlib
from numpy.polynomial import legendre as L
import public_meshes as pm
from femgran.fem import read_mesh, assemble_elasticity
from femgran.fem.modes import solve_modes
from femgran.materials import Material
S=Material(E=200e9,nu=0.3,rho=8000.)
E,nu,rho,t,a=200e9,0.3,8000.,0.05,10.0; D=E*t**3/(12*(1-nu**2)); N=16
xq,wq=L.leggauss(N+4); s=a/2
def basis(x, der=0):
    out=[]
    for k in range(N):
        c=np.zeros(N);c[k]=1
        out.append(L.legval(x,L.legder(c,der) if der else c)/s**der)
    return np.array(out)
P,P1,P2=basis(xq),basis(xq,1),basis(xq,2); w=wq*s
A=lambda X,Y:(X*w)@Y.T
A00,A11,A22,A20=A(P,P),A(P1,P1),A(P2,P2),A(P2,P)
K=D*(np.kron(A22,A00)+np.kron(A00,A22)+nu*(np.kron(A20,A20.T)+np.kron(A20.T,A20))+2*(1-nu)*np.kron(A11,A11))
M=rho*t*np.kron(A00,A00)
lam,V=sl.eigh(K,M)
fk=np.sqrt(np.abs(lam))/(2*np.pi)
h=float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
path=pm.plate(pathlib.Path(tempfile.mkdtemp())/"p.msh",10,10,0.05,h,layers=1)
model=assemble_elasticity(read_mesh(path),S,clamp=())
modes=solve_modes(model,14,classify="auto")
X=model.node_coordinates
top=np.abs(X[:,2]-0.025)<1e-9
xi=(X[top,0]-5)/5; eta=(X[top,1]-5)/5
Bx=basis(xi); By=basis(eta)
W=np.einsum('iq,jq->ijq',Bx,By).reshape(N*N,-1)  # (N*N, nodes)
wk=(V[:,3:11].T@W)  # Kirchhoff modes 4..11 at nodes
sh=modes.shapes
uz=sh[3*np.flatnonzero(top)+2][:,6:14].T
print("FEM f:", np.round(modes.frequencies[6:14],4)); print("Kir f:", np.round(fk[3:11],4))
mac=(uz@wk.T)**2/np.outer((uz*uz).sum(1),(wk*wk).sum(1))
np.set_printoptions(precision=3,suppress=True,linewidth=150)
print("MAC FEM 7-14 (rows) x Kirchhoff 4-11 (cols):"); print(mac)
