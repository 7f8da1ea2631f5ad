"""Extended optimal power flow (thesis ch. 3) with CasADi and IPOPT."""
