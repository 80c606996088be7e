"""Symbolic check (sympy) of the HydM paper's printed equations, one test per equation.

Each printed formula is typed in from the paper and compared with what the
definitions give: the modified-DH chain product of Table 1 (``RotX(alpha_{i-1})
TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``) or the elementary rotations of Eq. (37).

Identities are decided exactly: sines and cosines are independent symbols ``s_i, c_i``
(sums of angles expanded by the addition theorems), and a difference is zero when
its remainder modulo the ideal ``c_i^2 + s_i^2 - 1`` is zero (those generators are a
Groebner basis in lex order with every ``c`` before every ``s``).

The results are listed, equation by equation, in ``docs/paper-notes.md``.
"""

from __future__ import annotations

from functools import cache

import pytest
import sympy as sp

c1, c2, c3, c4, c5, c6 = sp.symbols("c1:7")
s1, s2, s3, s4, s5, s6 = sp.symbols("s1:7")
C = {1: c1, 2: c2, 3: c3, 4: c4, 5: c5, 6: c6}
S = {1: s1, 2: s2, 3: s3, 4: s4, 5: s5, 6: s6}
ca, cb, cg, sa, sb, sg = sp.symbols("c_alpha c_beta c_gamma s_alpha s_beta s_gamma")
d1, a2, a3, a4, d5, d6 = sp.symbols("d1 a2 a3 a4 d5 d6")
# The given pose 0T6' of Eq. (2).
nx, ny, nz, ox, oy, oz, ax, ay, az, px, py, pz = sp.symbols("nx ny nz ox oy oz ax ay az px py pz")

COS = [c1, c2, c3, c4, c5, c6, ca, cb, cg]
SIN = [s1, s2, s3, s4, s5, s6, sa, sb, sg]
GENS = COS + SIN
IDEAL = [c * c + s * s - 1 for c, s in zip(COS, SIN, strict=True)]


def cs(*joints: int) -> tuple[sp.Expr, sp.Expr]:
    """cos and sin of theta_i + theta_j + ... by the addition theorems."""
    c, s = sp.Integer(1), sp.Integer(0)
    for j in joints:
        c, s = c * C[j] - s * S[j], s * C[j] + c * S[j]
    return sp.expand(c), sp.expand(s)


c23, s23 = cs(2, 3)
c234, s234 = cs(2, 3, 4)


def is_identity(expr: sp.Expr) -> bool:
    """Whether ``expr`` vanishes for every angle (remainder modulo c^2 + s^2 - 1 is 0)."""
    expr = sp.expand(expr)
    if expr == 0:
        return True
    _, remainder = sp.reduced(expr, IDEAL, *GENS, order="lex")
    return sp.expand(remainder) == 0


def rot_x(alpha_deg: int) -> sp.Matrix:
    c, s = sp.cos(sp.rad(alpha_deg)), sp.sin(sp.rad(alpha_deg))
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_z(c, s) -> sp.Matrix:
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def trans(x=0, y=0, z=0) -> sp.Matrix:
    return sp.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


# Table 1, read as (a_{i-1}, alpha_{i-1} [deg], d_i): the header's second "a_{i-1}" is alpha_{i-1}.
TABLE_1 = {1: (0, 0, d1), 2: (0, 90, 0), 3: (a2, 0, 0), 4: (a3, 0, 0), 5: (a4, -90, d5), 6: (0, -90, d6)}


def link(i: int) -> sp.Matrix:
    """T(i-1, i) of the modified DH convention."""
    a, alpha, d = TABLE_1[i]
    return rot_x(alpha) * trans(x=a) * rot_z(C[i], S[i]) * trans(z=d)


def link_inverse(i: int) -> sp.Matrix:
    """T(i-1, i)^-1 = TransZ(-d) RotZ(-theta) TransX(-a) RotX(-alpha), from the definition."""
    a, alpha, d = TABLE_1[i]
    return trans(z=-d) * rot_z(C[i], -S[i]) * trans(x=-a) * rot_x(-alpha)


@cache
def chain(first: int, last: int) -> sp.Matrix:
    """(first-1)T(last) = T(first-1, first) ... T(last-1, last), expanded."""
    T = sp.eye(4)
    for i in range(first, last + 1):
        T = T * link(i)
    return T.applyfunc(sp.expand)


GIVEN = sp.Matrix([[nx, ox, ax, px], [ny, oy, ay, py], [nz, oz, az, pz], [0, 0, 0, 1]])  # Eq. (2)


def on_the_arm(expr: sp.Expr) -> sp.Expr:
    """``expr`` with the given pose 0T6' replaced by the arm's own pose 0T6 (Eq. 1 product)."""
    T = chain(1, 6)
    names = [[nx, ox, ax, px], [ny, oy, ay, py], [nz, oz, az, pz]]
    return sp.expand(
        sp.sympify(expr).subs({names[r][k]: T[r, k] for r in range(3) for k in range(4)}, simultaneous=True)
    )


ELEMENT = {"n": 0, "o": 1, "a": 2, "p": 3}
ROW = {"x": 0, "y": 1, "z": 2}

# ---------------------------------------------------------------- Eq. (1): 0T6
EQ1 = {
    "nx": c1 * c234 * c5 * c6 - s1 * s5 * c6 + c1 * s234 * s6,
    "ny": s1 * c234 * c5 * c6 + c1 * s5 * c6 + s1 * s234 * s6,
    "nz": s234 * c5 * c6 - c234 * s6,
    "ox": -c1 * c234 * c5 * s6 + s1 * s5 * s6 + c1 * s234 * c6,
    "oy": -s1 * c234 * c5 * s6 - c1 * s5 * s6 + s1 * s234 * c6,
    "oz": -s234 * c5 * s6 - c234 * c6,
    "ax": -c1 * c234 * s5 - s1 * c5,
    "ay": -s1 * c234 * s5 + c1 * c5,
    "az": -s234 * s5,
    "px": c1 * (a2 * c2 + a3 * c23 + a4 * c234 - d5 * s234) - d6 * (c1 * c234 * s5 + s1 * c5),
    "py": s1 * (a2 * c2 + a3 * c23 + a4 * c234 - d5 * s234) - d6 * (s1 * c234 * s5 - c1 * c5),
    "pz": a2 * s2 + d1 + a3 * s23 + a4 * s234 + d5 * c234 - d6 * s234 * s5,
}


@pytest.mark.parametrize("element", list(EQ1))
def test_eq_1_element_matches_the_dh_chain_product(element):
    T = chain(1, 6)
    assert is_identity(EQ1[element] - T[ROW[element[1]], ELEMENT[element[0]]])


def test_eq_1_bottom_row_is_0_0_0_1():
    assert list(chain(1, 6)[3, :]) == [0, 0, 0, 1]


# ---------------------------------------------------------------- Eq. (3): 1T6' = 0T1^-1 0T6'
EQ3 = sp.Matrix(
    [
        [nx * c1 + ny * s1, ox * c1 + oy * s1, ax * c1 + ay * s1, px * c1 + py * s1],
        [-nx * s1 + ny * c1, -ox * s1 + oy * c1, -ax * s1 + ay * c1, -px * s1 + py * c1],
        [nz, oz, az, pz - d1],
        [0, 0, 0, 1],
    ]
)
EQ3_TRUE = (link_inverse(1) * GIVEN).applyfunc(sp.expand)


def test_link_inverse_really_inverts_the_link():
    for i in range(1, 7):
        assert all(is_identity(e) for e in (link_inverse(i) * link(i) - sp.eye(4)))


@pytest.mark.parametrize("row, col", [(r, k) for r in range(4) for k in range(4)])
def test_eq_3_element_is_the_given_pose_seen_from_frame_1(row, col):
    assert is_identity(EQ3[row, col] - EQ3_TRUE[row, col])


# ---------------------------------------------------------------- Eq. (4): 1T6
EQ4 = sp.Matrix(
    [
        [
            c234 * c5 * c6 + s234 * s6,
            -c234 * c5 * s6 + s234 * c6,
            -c234 * s5,
            a2 * c2 + a3 * c23 + a4 * c234 - d5 * s234 - d6 * c234 * s5,
        ],
        [s5 * c6, -s5 * s6, c5, d6 * c5],
        [
            s234 * c5 * c6 - c234 * s6,
            -s234 * c5 * s6 - c234 * c6,
            -s234 * s5,
            a2 * s2 + a3 * s23 + a4 * s234 + d5 * c234 - d6 * s234 * s5,
        ],
        [0, 0, 0, 1],
    ]
)


@pytest.mark.parametrize("row, col", [(r, k) for r in range(4) for k in range(4)])
def test_eq_4_element_matches_the_chain_1t2_to_5t6(row, col):
    assert is_identity(EQ4[row, col] - chain(2, 6)[row, col])


# ---------------------------------------------------------------- Eqs. (5)-(11)
# (equation, element (1-based) of 1T6 and 1T6', printed left side, printed right side)
EQ5_11 = {
    "5": ((1, 4), a2 * c2 + a3 * c23 + a4 * c234 - d5 * s234 - d6 * c234 * s5, px * c1 + py * s1),
    "6": ((2, 4), d6 * c5, -px * s1 + py * c1),
    "7": ((3, 4), a2 * s2 + a3 * s23 + a4 * s234 + d5 * c234 - d6 * s234 * s5, pz - d1),
    "8": ((1, 3), -c234 * s5, ax * c1 + ay * s1),
    "9": ((2, 3), c5, -ax * s1 + ay * c1),
    "10": ((3, 3), -s234 * s5, az),
    "11": ((2, 1), s5 * c6, -nx * s1 + ny * c1),
}


@pytest.mark.parametrize("equation", list(EQ5_11))
def test_eqs_5_to_11_pair_the_right_elements_of_1t6_and_1t6_given(equation):
    (row, col), left, right = EQ5_11[equation]
    assert is_identity(left - chain(2, 6)[row - 1, col - 1])  # left: forward kinematics (Eq. 4)
    assert is_identity(right - EQ3_TRUE[row - 1, col - 1])  # right: the given pose (Eq. 3)
    assert is_identity(on_the_arm(left - right))  # and they agree on the arm's own pose


# ---------------------------------------------------------------- Eqs. (12)-(16): theta1, theta5, theta234
def test_eq_12_holds_on_every_pose_of_the_arm():
    assert is_identity(on_the_arm((-ax * s1 + ay * c1) * d6 - (-px * s1 + py * c1)))


def test_eq_13_tangent_of_theta1_is_the_wrist_centre_ratio():
    # theta1 = arctan((py - d6 ay) / (px - d6 ax)) <=> (py - d6 ay) c1 - (px - d6 ax) s1 = 0.
    assert is_identity(on_the_arm((py - d6 * ay) * c1 - (px - d6 * ax) * s1))


def test_eq_13_arctan_fixes_theta1_only_modulo_pi():
    # The same ratio holds for theta1 + pi (c1, s1 -> -c1, -s1): arctan cannot tell them apart.
    flipped = (py - d6 * ay) * (-c1) - (px - d6 * ax) * (-s1)
    assert is_identity(on_the_arm(flipped))


def test_eq_14_the_arccos_argument_is_cos_theta5():
    assert is_identity(on_the_arm(-ax * s1 + ay * c1) - c5)


def test_eq_15_c234_times_s5_is_minus_the_a_x_term():
    assert is_identity(on_the_arm(c234 * s5 + (ax * c1 + ay * s1)))


def test_eq_16_s234_times_s5_is_minus_a_z():
    assert is_identity(on_the_arm(s234 * s5 + az))


# ---------------------------------------------------------------- Eqs. (17)-(21): the planar problem
# m and n as printed (their s5 denominators cleared by multiplying through by s5).
M_TIMES_S5 = (px * c1 + py * s1) * s5 + a4 * (ax * c1 + ay * s1) - d5 * az - d6 * (ax * c1 + ay * s1) * s5
N_TIMES_S5 = (pz - d1) * s5 + a4 * az + d5 * (ax * c1 + ay * s1) - d6 * az * s5


def test_eq_17_gives_a2_c2_plus_a3_c23_on_the_arm():
    assert is_identity(on_the_arm(M_TIMES_S5 - (a2 * c2 + a3 * c23) * s5))


def test_eq_18_gives_a2_s2_plus_a3_s23_on_the_arm():
    assert is_identity(on_the_arm(N_TIMES_S5 - (a2 * s2 + a3 * s23) * s5))


def test_eq_21_sum_of_squares_of_eqs_19_and_20_leaves_only_c3():
    m, n = a2 * c2 + a3 * c23, a2 * s2 + a3 * s23  # Eqs. (19), (20)
    assert is_identity(2 * a2 * a3 * c3 - (m**2 + n**2 - a2**2 - a3**2))


# ---------------------------------------------------------------- Eqs. (23)-(25): theta2
def test_eq_23_rewrites_eq_19():
    assert is_identity((a2 + a3 * c3) * c2 - a3 * s3 * s2 - (a2 * c2 + a3 * c23))


def test_eq_24_rewrites_eq_20():
    assert is_identity(a3 * s3 * c2 + (a2 + a3 * c3) * s2 - (a2 * s2 + a3 * s23))


def test_eq_25_eliminating_s2_gives_c2():
    m, n = a2 * c2 + a3 * c23, a2 * s2 + a3 * s23
    assert is_identity(((a2 + a3 * c3) ** 2 + (a3 * s3) ** 2) * c2 - (m * (a2 + a3 * c3) + n * a3 * s3))


# ---------------------------------------------------------------- Eq. (27): 3T6 (forward kinematics)
EQ27 = sp.Matrix(
    [
        [c4 * c5 * c6 + s4 * s6, -c4 * c5 * s6 + s4 * c6, -c4 * s5, a3 + a4 * c4 - d5 * s4 - d6 * c4 * s5],
        [s4 * c5 * c6 - c4 * s6, -s4 * c5 * s6 - c4 * c6, -s4 * s5, a4 * s4 + d5 * c4 - d6 * s4 * s5],
        [-s5 * c6, s5 * s6, -c5, -d6 * c5],
        [0, 0, 0, 1],
    ]
)


@pytest.mark.parametrize("row, col", [(r, k) for r in range(4) for k in range(4)])
def test_eq_27_element_is_the_forward_kinematics_3t6(row, col):
    # Eq. (27) is 3T4 4T5 5T6 from the link parameters; the text calls it "the given position" (labels of
    # Eqs. 27 and 28 swapped in the text).
    assert is_identity(EQ27[row, col] - chain(4, 6)[row, col])


# ---------------------------------------------------------------- Eq. (28): 3p6' (the given position)
EQ28 = [
    -a2 * c3 + px * c1 * c23 + py * s1 * c23 + pz * s23 - d1 * s23,
    a2 * s3 - px * c1 * s23 - py * s1 * s23 + pz * c23 - d1 * c23,
    px * s1 - py * c1,
    1,
]
EQ28_TRUE = (link_inverse(3) * link_inverse(2) * link_inverse(1) * sp.Matrix([px, py, pz, 1])).applyfunc(sp.expand)


@pytest.mark.parametrize("row", range(4))
def test_eq_28_element_is_the_given_position_in_frame_3(row):
    assert is_identity(EQ28[row] - EQ28_TRUE[row])


# ---------------------------------------------------------------- Eqs. (29)-(33): theta4
EQ29 = (a3 + (a4 - d6 * s5) * c4 - d5 * s4, EQ28[0])
EQ30 = ((a4 - d6 * s5) * s4 + d5 * c4, EQ28[1])


@pytest.mark.parametrize("equation, pair, element", [("29", EQ29, 0), ("30", EQ30, 1)])
def test_eqs_29_and_30_equate_the_position_column_of_3t6_with_3p6_given(equation, pair, element):
    left, right = pair
    assert is_identity(left - chain(4, 6)[element, 3])
    assert is_identity(on_the_arm(left - right))


U = -a2 * c3 - a3 + px * c1 * c23 + py * s1 * c23 + pz * s23 - d1 * s23
V = a2 * s3 - px * c1 * s23 - py * s1 * s23 + pz * c23 - d1 * c23


def test_eq_31_with_the_printed_u_holds_on_the_arm():
    assert is_identity(on_the_arm((a4 - d6 * s5) * c4 - d5 * s4 - U))


def test_eq_32_with_the_printed_v_holds_on_the_arm():
    assert is_identity(on_the_arm((a4 - d6 * s5) * s4 + d5 * c4 - V))


def test_eq_33_eliminating_c4_gives_s4():
    e = a4 - d6 * s5
    u, v = e * c4 - d5 * s4, e * s4 + d5 * c4  # Eqs. (31), (32)
    assert is_identity((e**2 + d5**2) * s4 - (v * e - u * d5))


def test_eq_34_arcsin_argument_is_s4_on_the_arm():
    e = a4 - d6 * s5
    assert is_identity(on_the_arm(V * e - U * d5) - (e**2 + d5**2) * s4)


def test_eq_35_arccos_argument_times_s5_is_s5_c6():
    assert is_identity(on_the_arm(-nx * s1 + ny * c1) - s5 * c6)


# ---------------------------------------------------------------- Eq. (36): the theta6 sign rule
EQ36 = [
    nx * (c1 * c234 * c5 - s1 * s5) + ny * (s1 * c234 * c5 + c1 * s5) + nz * s234 * c5,
    -nx * (c1 * c234 * s5 + s1 * c5) - ny * (s1 * c234 * s5 - c1 * c5) - nz * s234 * s5,
    -nx * c1 * s234 - ny * s1 * s234 + nz * c234,
]


@pytest.mark.parametrize("row", range(3))
def test_eq_36_element_is_x6_given_in_frame_5(row):
    R05 = chain(1, 5)[:3, :3]
    true = (R05.T * sp.Matrix([nx, ny, nz])).applyfunc(sp.expand)
    assert is_identity(EQ36[row] - true[row])


def test_eq_35_sign_rule_cos_x6_z5_is_minus_s6_so_plus_sign_when_nonpositive():
    # On the arm, cos(x6, z5) = -s6: nonpositive <=> s6 >= 0 <=> theta6 = +arccos(...), as the text says.
    assert is_identity(on_the_arm(EQ36[2]) + s6)


# ---------------------------------------------------------------- Eq. (37): z-y-z Euler angles
EQ37_PRINTED = sp.Matrix(
    [
        [ca * cb * cg - sa * sg, -ca * cb * sg - sa * cg, ca * sb],
        [ca * sb * cg + ca * sg, -sa * cb * sg + ca * cg, sa * sb],
        [-sb * cg, sb * sg, cb],
    ]
)
EQ37_TRUE = (
    sp.Matrix([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    * sp.Matrix([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    * sp.Matrix([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
).applyfunc(sp.expand)
EQ37_ERRATA = {(1, 0): sa * cb * cg + ca * sg}
"""The corrected (2,1) element: the paper prints c_alpha s_beta c_gamma + c_alpha s_gamma."""


@pytest.mark.parametrize("row, col", [(r, k) for r in range(3) for k in range(3) if (r, k) not in EQ37_ERRATA])
def test_eq_37_element_matches_rot_z_rot_y_rot_z(row, col):
    assert is_identity(EQ37_PRINTED[row, col] - EQ37_TRUE[row, col])


def test_eq_37_printed_element_2_1_is_wrong_and_the_corrected_one_is_right():
    assert not is_identity(EQ37_PRINTED[1, 0] - EQ37_TRUE[1, 0])  # the erratum
    assert is_identity(EQ37_ERRATA[(1, 0)] - EQ37_TRUE[1, 0])


def test_eq_37_printed_matrix_is_not_a_rotation():
    # The erratum is not harmless: with it the printed matrix is not orthogonal (column 1 not unit).
    col = EQ37_PRINTED[:, 0]
    norm_sq = sp.expand(col.dot(col))
    assert not is_identity(norm_sq - 1)
