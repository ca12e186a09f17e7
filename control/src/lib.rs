//! The paper's impedance-modulation controller, wheel plant and metrics (pure).
