"""The exact model as yardstick: the ESR oracle (expectimax over (state, accrued, t)) and walks
through the model under any decision rule."""
