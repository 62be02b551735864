//! Configurations that pass the checks of their keys but ask for more than a run can give.
