"""The optimizers behind one interface: the GA of §III-D, an OpenAI-ES and evosax's strategies."""
