"""Plain-Python analysis of drill-collar vibration: Lyapunov exponents, Poincare sections, spectra."""
