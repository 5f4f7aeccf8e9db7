"""Retrospective cost adaptive control (RCAC), Eqs. (19)-(22) and (34).

Controller, Eq. (19)/(34): u(k) = theta(k) Phi(k) with the regressor
Phi(k) = phi(k-1) = [u(k-1..k-nc), z(k-1..k-nc), w(k-1..k-nc)], w the exogenous signal
(r for the 1-DOF plant, q1 for the 2-DOF chain).

Retrospective performance (Rahman, Xie and Bernstein, IEEE CSM 2017; ref. [18]):
zhat(theta, k) = z(k) - u_f(k) + Phi_f(k) theta with u_f = G_f u, Phi_f = G_f Phi and
G_f(q) = sum_i H_i q^-i built from the Markov parameters of u -> z (sign included: z = r - y).
theta(k) minimises, recursively,

    sum_j lambda^(k-j) [s^2 zhat(theta, j)^2 + R_u (Phi(j) theta)^2]
        + lambda^k (theta - theta0)' P0^-1 (theta - theta0),   P0 = alpha I,

i.e. recursive least squares with two unit-weight rows per step, a1 = s Phi_f, b1 = s (u_f - z)
and a2 = sqrt(R_u) Phi, b2 = 0, after P <- P / lambda (forgetting acts on every term).

Two parameterisations (docs/reproduction.md, "RCAC forms"):

- ``standard``: s = 1; alpha and R_u carry the units of the plant (alpha ~ 1/H_d^2).
- ``paper``: s = 1/H_d for G_f = H_d q^-d, so row 1 is Phi(k-d) theta -> U(k-d) =
  u(k-d) - z(k)/H_d, the target form of Eqs. (20)-(22) (their k-1/k-2 typo read as k-2 in
  both places); alpha and R_u are then dimensionless. The two are the same algorithm with
  alpha_standard = alpha_paper / H_d^2 and R_u,standard = R_u,paper H_d^2. For a G_f with
  several terms (an extension), s = 1/g_lead, the leading nonzero coefficient of G_f.

The package, one job per module:

- ``config``: :class:`~.config.RcacConfig`, its settings and the forms (``paper_to_standard``);
- ``filter_design``: G_f from the nominal model or given Markov parameters;
- ``linalg``: the reproducible vector and matrix loops the kernel is made of;
- ``square_root_rls``: the RLS update in Potter's square-root form;
- ``force_bound``: the force bound that grows;
- ``kernel``: the arrays the kernel works on, ``rcac_step`` and ``rcac_record``;
- ``controller``: :class:`~.controller.RcacController` and ``build`` (the registry's entry);
- ``response``: the final-theta controller's frequency response (the analysis reads it).
"""
