"""Stokesian dynamics (`case.hydrodynamics: stokesian`): the near field as a layer over the far field."""
