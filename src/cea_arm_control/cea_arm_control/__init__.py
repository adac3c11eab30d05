"""1 kHz PD + gravity-compensation joint controller node for the CEA-LIST 6R arm."""
