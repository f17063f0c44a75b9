# HOZ's 22 target classes (protocol: target suites). Every class is seen in training.
name: hoz22
targets: [AlarmClock, Book, Bowl, CellPhone, Chair, CoffeeMachine, DeskLamp, FloorLamp, Fridge,
  GarbageCan, Kettle, Laptop, LightSwitch, Microwave, Pan, Plate, Pot, RemoteControl, Sink,
  StoveBurner, Television, Toaster]
unseen: []
