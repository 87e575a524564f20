//! Simulation of the site, trajectories and observations (spec §9).
