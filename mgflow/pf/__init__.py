"""Newton-Raphson power flow with droop and hierarchically controlled units."""
