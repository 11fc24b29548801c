//! ngspice export
