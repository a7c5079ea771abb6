"""guia_testing: the pytest plugin of guia (fixtures `mesh`, `service`, `probe`)."""
