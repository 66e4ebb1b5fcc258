"""PaIML (paper §III-C): the weights ``q`` predicted from the friction and the car's state."""
