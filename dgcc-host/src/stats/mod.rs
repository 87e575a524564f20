//! Statistics of the evaluation protocol (spec §9).
