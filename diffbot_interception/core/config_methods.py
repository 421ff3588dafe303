"""Hand-written methods of the generated parameter sections (:mod:`.config_types`)."""
from __future__ import annotations


class FosmcMethods:
    """What ``fosmc.*`` answers beyond its fields."""

    def gains_for(self, strategy: str) -> tuple[float, ...]:
        """``fosmc.gains.<strategy>``: FOSMC's [g1, g2] tuned for that strategy (Table 3)."""
        try:
            return {'reference': self.gains_reference, 'line_of_sight': self.gains_line_of_sight,
                    'interception': self.gains_interception}[strategy]
        except KeyError:
            raise ValueError(f'no FOSMC gains for strategy {strategy!r}') from None
