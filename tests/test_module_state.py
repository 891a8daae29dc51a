"""No module-level mutable state: cached data are read-only, the constants cannot be changed, and
CHOLMOD's options (cvxopt's, global to the process) are set for each call and put back."""
import numpy as np
import pytest
import scipy.sparse as sp

from femurbook.fe.factor import SparsityPattern


def _laplacian(n=30):
    """A 1D Laplacian plus the identity: SPD, its solution known by a dense solve."""
    return sp.csr_matrix(sp.diags([-np.ones(n - 1), 3.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]))


def test_cholmod_sets_its_options_for_its_calls_and_restores_the_callers():
    cholmod = pytest.importorskip("cvxopt.cholmod")
    from femurbook.fe.backends import CholmodEngine

    saved = dict(cholmod.options)
    try:
        cholmod.options.clear()
        cholmod.options["supernodal"] = 0  # another user of cvxopt in the process: simplicial
        K = _laplacian()
        engine = CholmodEngine(SparsityPattern(K))
        assert dict(cholmod.options) == {"supernodal": 0}
        engine.factor(K)
        assert dict(cholmod.options) == {"supernodal": 0}  # not the engine's 2, and no "postorder" left behind
        b = np.arange(1.0, 31.0)
        np.testing.assert_allclose(engine.solve(b), np.linalg.solve(K.toarray(), b), rtol=1e-12)
    finally:
        cholmod.options.clear()
        cholmod.options.update(saved)


def test_cached_data_are_read_only():
    from femurbook.femur import TABLE1
    from femurbook.femur.shape_model import _shape_model
    from femurbook.femur.surface import _tri_coefficients, femur_topology

    for a in (*_shape_model(), _tri_coefficients(4)[1], femur_topology()[0][1], *TABLE1.values()):
        with pytest.raises(ValueError, match="read-only"):
            a[..., 0] = 0.0 if a.dtype.kind == "f" else 0
    assert isinstance(femur_topology(), tuple) and isinstance(_tri_coefficients(4)[0], tuple)


def test_registries_cannot_be_changed():
    from femurbook.fe.elements import KINDS
    from femurbook.pipeline.course.checks import EXERCISES
    from femurbook.pipeline.notebooks import ADMONITIONS

    graded = ["0.1", "0.2", "1.1", "1.2", "1.3", "1.4", "2.1", "2.2", "2.3", "2.4", "3.1", "3.2", "3.3", "3.4",
              "3.5", "4.1", "4.2", "4.3", "5.1", "5.2", "5.3", "5.4", "6.1", "6.2", "6.3", "6.4", "6.5", "7.1",
              "7.2", "7.3", "8.1", "8.2", "8.3", "9.1", "9.2", "10.1", "10.2", "10.3", "11.1", "11.2"]
    assert list(EXERCISES) == graded                       # every graded exercise, in the chapters' order
    assert ADMONITIONS["seealso"] == "See also" and ADMONITIONS["tip"] == "Tip"
    assert list(KINDS) == ["bars", "shells", "beams", "solids"]  # the assembly order
    for registry in (EXERCISES, ADMONITIONS, KINDS):
        with pytest.raises(TypeError):
            registry["x"] = None


def test_table1_is_defined_once_and_the_stance_case_is_it_by_site():
    from femurbook.femur import TABLE1, load_sources
    from femurbook.femur import loadcases as lc

    assert lc.TABLE1 is load_sources.TABLE1 is TABLE1  # one table, re-exported
    stance = lc.activity("stance")
    assert set(stance.forces) == set(lc.TABLE1_SITES.values()) and lc.is_paper_stance(stance)
    for group, site in lc.TABLE1_SITES.items():
        np.testing.assert_array_equal(stance.forces[site], TABLE1[group])
    stance.forces["hip_contact"][0] = 0.0  # a case's forces are its own: the paper's table is untouched
    assert TABLE1["joint_contact"][0] == -520.0 and lc.is_paper_stance(lc.activity("stance"))
