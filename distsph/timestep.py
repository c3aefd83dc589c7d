"""Adaptive time step (SCHEME.md; Monaghan & Kos 1999, the paper's eq. 20 fixed):

    dt = CFL min_i { sqrt(h/|a_i|),  h / (c_s + h max_j |v_ij . r_ij| / (r_ij^2 + eta^2)) }

with eta = 0 in the paper (and by default). ``time.closing_softening`` sets
eta^2 / h^2; Monaghan (1992) takes 0.01, the eta^2 of his viscosity's mu_ij
(viscosity.py). Why a case may name it: as two particles close on one point
the paper's term grows as |v_ij| / r_ij without bound, and the step collapses
(``limiter.py``); softened, it is at most |v_ij| / (2 eta), about 5 |v_ij| / h,
and the step stays near c_s's. Nothing in the scheme divides by r_ij (the
Gaussian's gradient is smooth through r = 0), so the pair may then pass through
each other. Measured where a breaker's pair collapsed the step: see
docs/results/wide_kernel/ section 6.

Each particle's bracket is reduced on the device (``atomic_min``) during the
first derivative evaluation of a step; the host reads one number per step, and
the distributor takes the minimum over ranks (one allreduce). A step below
``time.dt_min_ratio`` times the still-water step cfl h / c_s has collapsed (a
force or a closing speed blew up while staying finite): ``Solver.step`` stops
the run there instead of letting it crawl.
"""


import warp as wp


def make_dt_candidate(scalar):
    S = scalar
    V = wp.types.vector(3, S)

    @wp.func
    def dt_candidate(a: V, vmax: S, h: S, cs: S):
        amag = wp.length(a)
        dt = h / (cs + h * vmax)
        if amag > S(0.0):
            dt = wp.min(dt, wp.sqrt(h / amag))
        return dt

    return dt_candidate
