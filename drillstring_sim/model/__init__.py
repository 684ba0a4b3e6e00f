"""The finite-element model of the drill collar and its modes (no ROS import).

``config`` (one typed, validated :class:`ModelConfig`) -> ``elements`` (Timoshenko beam element
matrices) -> ``assembly`` (:class:`FiniteElementModel`, boundary conditions) -> ``modal``
(:class:`ModalAnalysis`, the reduced :class:`ModalModel`).

May import: numpy, scipy and this folder.  Public names: ``config.ModelConfig``,
``config.apply_overrides``, ``elements.TimoshenkoBeamElement``, ``assembly.FiniteElementModel``,
``modal.ModalAnalysis``, ``modal.ModalModel`` (also at ``drillstring_sim``'s top level).
"""
