"""Adapters of the drill-string models to the generic chaos code (no ROS import).

``tangent_flow`` (:class:`DrillstringTangentFlow`: the lateral modal model as a TangentFlow),
``torsion_flow`` (:class:`ChainTangentFlow`: the torsional chain through its stick/slip
switches), ``operating_point`` (:class:`AnalysisSettings`, :func:`analyse_point`: settle,
section, exponents and spectrum at one rpm), ``stick_slip`` (:func:`severity`, :class:`StickSlipMonitor`: the
stick-slip index, stick fraction, period and flag of a bit-speed series), ``whirl``
(:func:`whirl`: forward/backward whirl and sustained contact of a lateral motion).

May import: ``drillstring_sim`` (not its ``ros/``), ``drillstring_analysis.chaos`` and this folder.
"""
