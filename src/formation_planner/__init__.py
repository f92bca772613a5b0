"""Multi-robot formation planning: scenario model, MILP and CCILQ planners, closed-loop simulator."""
