"""Materials used by both phases: the air and the gas constant, the liquid fuels, and the
film rules that mix a fuel's vapour with the carrier (docs/architecture.md)."""
