"""fiducial_nav: the SPHERES Goggles' relative navigation (Tweddle 2010, chapter 3).

A camera model (:mod:`.camera`), a target of four concentric contrasting circles
(:mod:`.target`), a renderer for tests and studies (:mod:`.render`), detection (:mod:`.detect`),
exterior orientation by Haralick's iterative method (:mod:`.pose`) and a multiplicative
extended Kalman filter (:mod:`.mekf`).
"""
