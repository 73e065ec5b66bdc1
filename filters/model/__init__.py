"""The data the stages pass along: the prepared mesh, skeletons and motions, the rigged mesh."""
