"""Malformed problems raise ProblemError naming the field, before any backend runs."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import solvers
from workbench.errors import ProblemError, WorkbenchError

BACKENDS = solvers.installed_backends() + ["qpsolvers:daqp"]


def base() -> dict:
    return {
        "P": np.diag([1.0, 2.0, 3.0]),
        "q": np.array([1.0, -1.0, 0.5]),
        "G": np.array([[1.0, 1.0, 1.0], [-1.0, 0.0, 0.0]]),
        "h": np.array([-1.0, 2.0]),
        "A": np.array([[1.0, -1.0, 0.0]]),
        "b": np.array([0.2]),
        "lb": np.full(3, -5.0),
        "ub": np.full(3, 5.0),
    }


def with_(**change) -> qpsolvers.Problem:
    d = base()
    for k, v in change.items():
        d[k] = v
    return qpsolvers.Problem(**d)


def nan_at(name, idx):
    a = base()[name].copy()
    a[idx] = np.nan
    return {name: a}


FAULTS = {
    "nan in active h": (nan_at("h", 0), "h", r"h\[0\] = nan"),
    "nan in P": (nan_at("P", (1, 1)), "P", r"P has a non-finite entry \(nan\) at index \(1, 1\)"),
    "inf in q": ({"q": np.array([1.0, np.inf, 0.0])}, "q", "q has a non-finite entry"),
    "nan in b": (nan_at("b", 0), "b", "b has a non-finite entry"),
    "-inf in h": (
        {"h": np.array([-np.inf, 2.0])},
        "h",
        r"h\[0\] = -inf; h must be a number or inf",
    ),
    "+inf in lb": ({"lb": np.array([np.inf, 0.0, 0.0])}, "lb", r"lb\[0\] = inf"),
    "nan in G": (nan_at("G", (0, 2)), "G", "G has a non-finite entry"),
    "wrong length q": ({"q": np.ones(4)}, "q", r"q has shape \(4,\); expected \(3,\)"),
    "non-square P": (
        {"P": np.ones((3, 2))},
        "P",
        r"P has shape \(3, 2\); P must be a square matrix",
    ),
    "wrong width G": ({"G": np.ones((2, 4))}, "G", r"G has shape \(2, 4\); expected \(m, 3\)"),
    "wrong length h": ({"h": np.ones(3)}, "h", r"h has shape \(3,\); expected \(2,\)"),
    "lb > ub": ({"lb": np.array([0.0, 6.0, 0.0])}, "lb", r"lb\[1\] = 6.0 > ub\[1\] = 5.0"),
    "asymmetric P": (
        {"P": np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])},
        "P",
        "not symmetric",
    ),
    "indefinite P": ({"P": np.diag([1.0, -1.0, 1.0])}, "P", "not positive semidefinite"),
}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("fault", list(FAULTS))
def test_fault_raises_problem_error(backend, fault):
    change, field, message = FAULTS[fault]
    b = solvers.get_backend(backend)
    with pytest.raises(ProblemError, match=message) as e:
        b.setup(with_(**change))
    assert e.value.field == field
    assert b.qp is None  # nothing was set up


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_fault_in_update_raises_and_names_field(backend):
    b = solvers.get_backend(backend)
    b.setup(with_())
    with pytest.raises(ProblemError, match=r"h\[1\] = nan") as e:
        b.update(h=np.array([1.0, np.nan]))
    assert e.value.field == "h"
    with pytest.raises(ProblemError, match="unknown QP field 'c'; valid fields: P, q"):
        b.update(c=np.zeros(3))
    with pytest.raises(ProblemError, match=r"q has shape \(2,\); expected \(3,\)"):
        b.update(q=np.zeros(2))


def test_not_a_problem():
    with pytest.raises(ProblemError, match="expected a qpsolvers.Problem, got dict"):
        solvers.get_backend("daqp").setup(base())  # type: ignore[arg-type]


def test_sparse_pattern_change_is_refused():
    import scipy.sparse as sp

    d = base()
    d["P"] = sp.csc_matrix(d["P"])
    b = solvers.get_backend("osqp")
    b.setup(qpsolvers.Problem(**d))
    with pytest.raises(ProblemError, match="sparsity pattern changed"):
        b.update(P=sp.csc_matrix(np.ones((3, 3))))


UPDATE_FAULTS = {
    "nan in P": ({"P": np.diag([1.0, np.nan, 3.0])}, "P", r"P has a non-finite entry \(nan\)"),
    "inf in q": ({"q": np.array([0.0, -np.inf, 0.0])}, "q", "q has a non-finite entry"),
    "asymmetric P": ({"P": np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]])},
                     "P", "P is not symmetric"),
    # positive diagonal, eigenvalue -1: only the Cholesky attempt finds it
    "indefinite P": ({"P": np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])},
                     "P", r"P is not positive semidefinite: its smallest eigenvalue is -1"),
    "P of another rank": ({"P": np.ones(9)}, "P", r"P has shape \(9,\); expected \(3, 3\)"),
}


@pytest.mark.parametrize("fault", list(UPDATE_FAULTS))
def test_update_of_p_and_q_in_one_call_refuses_bad_numbers(fault):
    """The control loop's update of P and q (one compiled call: finiteness, symmetry, a
    Cholesky attempt) names what is wrong and writes nothing; the next good update solves."""
    change, field, message = UPDATE_FAULTS[fault]
    b = solvers.get_backend("daqp")
    b.setup(with_())
    good = {"P": np.diag([2.0, 2.0, 2.0]), "q": np.array([1.0, 0.0, -1.0])}
    b.update(**good)
    before = b.solve().x
    bad = {**good, **change}
    with pytest.raises(ProblemError, match=message) as e:
        b.update(**bad)
    assert e.value.field == field
    np.testing.assert_array_equal(b.qp.P, good["P"])  # nothing written
    np.testing.assert_array_equal(b.qp.q, good["q"])
    np.testing.assert_array_equal(b.solve().x, before)


def test_update_of_other_dtypes_and_orders_is_written():
    """Values the compiled path does not take (float32, lists, fields in another order)
    go through the plain path, and strided, Fortran-ordered or read-only arrays past the
    kernel's entry point (compiled for contiguous ones) through its dispatcher: the same QP."""
    b = solvers.get_backend("daqp")
    b.setup(with_())
    P, q = np.array([[2.0, 0.5, 0.0], [0.5, 4.0, 0.0], [0.0, 0.0, 1.0]]), np.array([1.0, -2.0, 0.5])
    b.update(P=P, q=q)
    want = b.solve()
    wide, long = np.zeros((6, 6)), np.zeros(6)
    wide[::2, ::2], long[::2] = P, q
    frozen_P, frozen_q = P.copy(), q.copy()
    frozen_P.flags.writeable = frozen_q.flags.writeable = False
    for P_, q_ in ((P.astype(np.float32), q), (P.tolist(), q.tolist()), (P, q),
                   (wide[::2, ::2], long[::2]), (np.asfortranarray(P), q), (frozen_P, frozen_q)):
        b.update(P=np.eye(3), q=np.zeros(3))
        b.update(q=q_, P=P_)
        np.testing.assert_array_equal(b.qp.P, P)
        np.testing.assert_array_equal(b.qp.q, q)
        sol = b.solve()
        assert sol.found
        np.testing.assert_allclose(sol.x, want.x, atol=1e-12)


def test_update_takes_one_mapping_and_the_same_arrays_again():
    """``update(fields)`` (a formulation's dict) writes what ``update(**fields)`` does; the
    same arrays passed again with new numbers are read again (their type checks skipped,
    not their values), one reshaped in place to another rank goes to the plain path, which
    names it, and a mapping mixed with keywords merges them."""
    b, ref = solvers.get_backend("daqp"), solvers.get_backend("daqp")
    b.setup(with_())
    ref.setup(with_())
    fields = {"P": np.diag([2.0, 3.0, 4.0]), "q": np.array([0.5, 0.5, -1.0])}
    for scale in (1.0, 2.0, 3.0):  # the same two arrays, refilled
        fields["P"][0, 0] = 2.0 * scale
        fields["q"][:] = [0.5 * scale, -0.5, 1.0]
        b.update(fields)
        ref.update(**{k: v.copy() for k, v in fields.items()})
        np.testing.assert_array_equal(b.qp.P, ref.qp.P)
        np.testing.assert_array_equal(b.qp.q, ref.qp.q)
        np.testing.assert_array_equal(b.solve().x, ref.solve().x)
    fields["q"][1] = np.nan
    with pytest.raises(ProblemError, match="q"):
        b.update(fields)
    fields["q"][1] = 0.0
    fields["P"].shape = (9,)  # the same object, now of rank 1: not the compiled path's type
    with pytest.raises(ProblemError, match="shape"):
        b.update(fields)
    fields["P"].shape = (3, 3)
    b.update(fields, h=np.array([-0.5, 1.0]))
    np.testing.assert_array_equal(b.qp.h, [-0.5, 1.0])
    np.testing.assert_array_equal(b.qp.P, fields["P"])
    with pytest.raises(WorkbenchError, match="both"):
        b.update(fields, q=np.zeros(3))
    with pytest.raises(WorkbenchError, match="mapping"):
        b.update([("q", np.zeros(3))])
