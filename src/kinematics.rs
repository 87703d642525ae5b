//! Forward kinematics (being written).
