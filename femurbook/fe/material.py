"""The paper's material: every bar, beam and shell is bone of one elastic modulus and Poisson's
ratio (the paper, p. 47, after Turner et al. 1999). The defaults of :class:`femurbook.Structure`,
the femur model and the plane problems all read them here."""

#: Young's modulus of bone, MPa (N/mm²)
E_BONE = 18000.0
#: Poisson's ratio of bone
NU_BONE = 0.3
