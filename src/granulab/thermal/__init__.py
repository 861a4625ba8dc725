"""Heat and mass transfer (issue 14): gas-particle heat and vapour exchange with named
Nusselt/Sherwood correlations (:mod:`.correlations`), saturation pressure
(:mod:`.saturation`), film drying and layering growth by seed 000's balances
(:mod:`.film`), contact conduction by 002 eq (11) (:mod:`.conduction`); the run-time
wiring is the ``thermal`` subsystem (:mod:`granulab.subsystems.thermal`)."""
