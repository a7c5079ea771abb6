<?xml version="1.0" encoding="UTF-8"?>
<sonidos>
  <sonido id="bienvenida" ruta="../../../../maps/sounds/bienvenida.ogg"/>
  <sonido id="vitrina1" ruta="../../../../maps/sounds/vitrina1.ogg"/>
  <sonido id="vitrina2" ruta="../../../../maps/sounds/vitrina2.ogg"/>
  <sonido id="despedida" ruta="../../../../maps/sounds/despedida.mp3"/>
  <sonido id="paso_por_favor" ruta="../../../../maps/sounds/paso_por_favor.wav"/>
  <sonido id="bateria_baja" ruta="../../../../maps/sounds/bateria_baja.mp3"/>
</sonidos>
